//! Training data: episode datasets from `rb2 collect` ([`dataset`]), the pose pairs
//! ([`poses`]), image preprocessing and RB2's augmentations ([`image`]), normalisation
//! statistics stored with every checkpoint ([`norm`]) and seeded shuffling ([`shuffle`]).
//!
//! Loading is synchronous and happens before training starts: frames are decoded, resized to
//! the preset's input size once and kept as `u8` tensors, so no loader thread competes with
//! libtorch's intra-op threads for the (two) cores during training; the trainer sets
//! `tch::set_num_threads` from the config.

pub mod dataset;
pub mod image;
pub mod norm;
pub mod poses;
pub mod shuffle;
