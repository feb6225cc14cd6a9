# Target-calibration tests render boards with the simulator's board renderer (sim/board_renderer.h).
set(KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim)
