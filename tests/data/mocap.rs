//! Data-suite tests for `danced::mocap`.
