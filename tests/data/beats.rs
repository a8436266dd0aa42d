//! Data-suite tests for `danced::beats`.
