# skeleton_fit_test fits the simulator's body (sim/body_model.h).
set(KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim)
