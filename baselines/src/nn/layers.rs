//! Layer helpers: the linear layers with RB2's initialisations.

use tch::nn;

/// `Linear(i, o)` with orthogonal weights of `gain` and zero bias (RB2's policy heads).
pub fn orthogonal(p: nn::Path, i: i64, o: i64, gain: f64) -> nn::Linear {
    nn::linear(
        p,
        i,
        o,
        nn::LinearConfig {
            ws_init: nn::Init::Orthogonal { gain },
            bs_init: Some(nn::Init::Const(0.0)),
            bias: true,
        },
    )
}

/// `Linear(i, o)` with tch's default (Kaiming-uniform) initialisation.
pub fn linear(p: nn::Path, i: i64, o: i64, bias: bool) -> nn::Linear {
    nn::linear(
        p,
        i,
        o,
        nn::LinearConfig {
            bias,
            ..Default::default()
        },
    )
}
