# The live capture test drives the stand-in rig through device/live_rig.h.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS kinmocap::device)
