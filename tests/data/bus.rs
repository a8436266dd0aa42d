//! Data-suite tests for `danced::bus`.
