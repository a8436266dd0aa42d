//! The real-time tick loop: clock → pose → buses, ramps, stop, e-stop, statistics (owner: issue 7).
