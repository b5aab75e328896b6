//! Simulation: integrators, controllers, scenarios.
