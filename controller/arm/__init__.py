"""The 2-DOF arm of paper 002: adaptive fuzzy control (type-1, interval type-2, type-3)
and PD-AFC-LS(-QC), as the runtime drives them."""
