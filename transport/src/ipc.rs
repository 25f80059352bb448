//! The iceoryx2 service flavour every shared-memory service of the bus uses, and iceoryx2's
//! failures as [`TransportError::Shm`]. The lowest room of the shared-memory side: [`crate::shm`]
//! and the wake service of [`crate::bus`] both build on it.

use iceoryx2::prelude::*;

use crate::TransportError;

/// The iceoryx2 service flavour of the fleet.
pub(crate) type S = ipc_threadsafe::Service;

/// A function turning iceoryx2's failure to make `what` into a [`TransportError::Shm`].
pub(crate) fn shm_err(what: &'static str) -> impl Fn(String) -> TransportError {
    move |reason| TransportError::Shm { what, reason }
}

/// FNV-1a of `bytes`: the ids of hosts, streams and wake-up events.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3)
    })
}
