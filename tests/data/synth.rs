//! Data-suite tests for `danced::synth`.
