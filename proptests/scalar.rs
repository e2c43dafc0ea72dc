//! The scalar layer: constants and real parts behave identically on f64 and dual numbers.

use num_dual::Dual64;
use proptest::prelude::*;
use shac::scalar::{c, re};
use shac_oracles::strategies::float_in;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// c(x) is exact and re(c(x)) = x on both scalar types; a dual's real part ignores ε.
    #[test]
    fn constants_round_trip(x in float_in(-1e3, 1e3), eps in float_in(-10.0, 10.0)) {
        prop_assert_eq!(re(c::<f64>(x)), x);
        prop_assert_eq!(re(c::<Dual64>(x)), x);
        prop_assert_eq!(re(Dual64::new(x, eps)), x);
        prop_assert_eq!(c::<Dual64>(x).eps, 0.0);
    }
}
