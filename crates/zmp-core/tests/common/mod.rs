//! Shared by the integration tests.

use zmp_core::StepPlan;

/// The plan of the paper's Fig. 5: two 0.3 m steps from 0.8 s, 0.7 s single and 0.1 s double
/// support (docs/method.md#reference-zmp-of-a-walk).
pub fn fig5_plan() -> StepPlan {
    StepPlan {
        start: 0.8,
        single_support: 0.7,
        double_support: 0.1,
        step_length: 0.3,
        steps: 2,
    }
}
