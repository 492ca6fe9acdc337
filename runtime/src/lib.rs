//! fdic runtime: the nonlinear simulator, scenarios, fault injection and the
//! filter runtime will live here (see the architecture). It depends on the
//! compiler's model IR only.
