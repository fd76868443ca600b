"""What a run writes: scene folders in the NOCS layout (atomically, with done-records) and the
obj_models/ tree."""
