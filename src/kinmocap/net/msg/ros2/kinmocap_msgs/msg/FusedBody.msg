uint32 person_id
FusedJoint[32] joints
