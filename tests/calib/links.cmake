# The joint-calibration test synchronizes its simulated streams first (sync/synchronizer.h).
# Target-calibration tests render boards with the simulator's board renderer (sim/board_renderer.h);
# the depth-offset test measures extrinsic errors with eval/metrics.h.
set(KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim kinmocap::eval kinmocap::sync)
