"""The names of a training run's logged values (torch-free, so artifact readers import them cheaply)."""

#: Loss terms of either pose head, in order (a head's unused terms are 0); L_grasp is their sum.
TERMS = ("seg_affordance", "seg_graspness", "seg_objectness", "rec_depth", "rec_quat", "rec_cell", "rec_residual",
         "rec_theta", "contact", "collision")
#: Validation metrics per epoch (``graspforge.model.validation``), in the epochs table's order; NaN where undefined.
VALIDATION_METRICS = ("val_auc_affordance", "val_auc_objectness", *(f"val_auc_graspness_{c}" for c in range(5)),
                      "val_approach_error_deg", "val_rotation_error_deg", "val_top10_precision")
