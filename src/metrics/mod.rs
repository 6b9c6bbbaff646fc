//! Evaluation metrics: Chamfer, F1, normal consistency, volumetric IoU (DESIGN §7).
