//! The music clock: audio, wall or lockstep; a value passed in, never a global (owner: issue 7).
