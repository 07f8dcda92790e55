# Override for bench/bench_sway.py and test/test_closed_loop_sway.py (issue 18): of the
# controller's options beyond the paper (issue 17, beyond_paper.yaml) only the acceleration
# feed-forward lead, with the preset's values. ASSUMPTION chosen by measurement: the lead makes
# the slew follow a shaped segment's start (its counterbalance valves otherwise hold it ~0.8 s,
# then it catches up), which halves what is left of the sway; the preset's higher gains and
# smooth band make the sway worse (bench/results.md, "Hanging payload").

/**/kbcrane_control_node:
  ros__parameters:
    # Acceleration feed-forward lead [s]: eq 29's v_ref becomes v_ref + tau * a_ref.
    ff_lead: [0.45, 0.05, 0.05]
