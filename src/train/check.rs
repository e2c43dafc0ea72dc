//! The training layer's entries in `shac check`: the gradient of one whole SHAC window against
//! both oracles ([`super::window_check`]).

use shac_oracles::NamedCheck;

/// The training layer's entries in `shac check`.
pub fn selfchecks() -> Vec<NamedCheck> {
    super::window_check::selfchecks()
}
