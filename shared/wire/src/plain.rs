//! Messages as bytes, for the bridge between hosts: the payloads are `#[repr(C)]`
//! plain data, so what crosses the network is their bytes, checked on arrival by
//! [`crate::Validate`] like any sample from shared memory.

use crate::messages::*;

/// A message whose bytes are the whole of it.
///
/// # Safety
///
/// Implement only for `#[repr(C)]` types made of integers and floats (and arrays of them):
/// every bit pattern is then some value (which [`crate::Validate`] may still refuse), and there
/// is nothing a byte copy would break. Padding bytes are copied as they are in memory.
pub unsafe trait Plain: Copy + 'static {
    /// The message's bytes, in this machine's byte order (the bridge joins hosts of one
    /// architecture; a length check catches another layout).
    fn to_bytes(&self) -> Vec<u8> {
        let n = std::mem::size_of::<Self>();
        let mut out = vec![0u8; n];
        // SAFETY: `out` holds n bytes; Self is plain data of n bytes (the trait's contract).
        unsafe { std::ptr::copy_nonoverlapping(self as *const Self as *const u8, out.as_mut_ptr(), n) };
        out
    }
    /// The message of `bytes`, which must be exactly its size; the length found otherwise.
    fn from_bytes(bytes: &[u8]) -> Result<Self, usize> {
        let n = std::mem::size_of::<Self>();
        if bytes.len() != n {
            return Err(bytes.len());
        }
        let mut v = std::mem::MaybeUninit::<Self>::zeroed();
        // SAFETY: n bytes into a value of n bytes; every bit pattern is a value of Self.
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), v.as_mut_ptr() as *mut u8, n);
            Ok(v.assume_init())
        }
    }
}

// SAFETY: each is #[repr(C)] and holds only u32, u64, f32 and arrays of them.
unsafe impl Plain for Perception {}
unsafe impl Plain for ActionPerceptionPair {}
unsafe impl Plain for CurrentModel {}
unsafe impl Plain for CurrentStrategy {}
unsafe impl Plain for EpisodeReport {}
unsafe impl Plain for Control {}
unsafe impl Plain for Status {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Validate;

    #[test]
    fn a_message_survives_its_bytes_and_a_wrong_length_is_named() {
        let c = Control { command: 1, last_iteration: 77 };
        let b = c.to_bytes();
        assert_eq!(b.len(), std::mem::size_of::<Control>());
        assert_eq!(Control::from_bytes(&b), Ok(c));
        assert_eq!(Control::from_bytes(&b[1..]), Err(b.len() - 1));
        let p = ActionPerceptionPair::new(3, &[0.5, -0.1], &[1.0; 6], &[0.4, 0.0], 0.4, true);
        let back = ActionPerceptionPair::from_bytes(&p.to_bytes()).unwrap();
        assert_eq!(back, p);
        assert!(back.validate().is_ok());
        // Bytes that are not a valid message decode, and validation refuses them.
        let mut bad = Control { command: 1, last_iteration: 0 }.to_bytes();
        bad[0] = 99;
        assert!(Control::from_bytes(&bad).unwrap().validate().is_err());
    }
}
