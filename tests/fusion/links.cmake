# The robust fusion tests simulate takes with ground truth.
set(KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim)
