//! `rb2-robot`: the environment every RB2 baseline runs against (DESIGN §8, §9).
