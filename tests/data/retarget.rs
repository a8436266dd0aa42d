//! Data-suite tests for `danced::retarget`.
