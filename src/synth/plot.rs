//! An SVG timeline of a plan (filled in below).
