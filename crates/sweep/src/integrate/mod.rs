//! Segment integrators, the accuracy ladder of SPEC.md section 4, behind one interface.
