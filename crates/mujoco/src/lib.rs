//! Safe wrapper over mujoco-sys (placeholder).
