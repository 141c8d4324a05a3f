//! FNV-1a (64-bit), the digest of agglomerate files' content and of the
//! configurations case summaries record: short, stable across builds and
//! platforms, and enough to tell two contents apart (not a cryptographic hash).

/// An FNV-1a 64-bit hasher.
#[derive(Clone, Copy, Debug)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv64 {
    pub fn new() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }

    /// Feed bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The digest as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// The digest of `bytes` as 16 hex digits.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h = Fnv64::new();
    h.write(bytes);
    h.hex()
}

#[cfg(test)]
mod tests {
    #[test]
    fn known_values() {
        // The FNV-1a 64-bit test vectors.
        assert_eq!(super::fnv1a_hex(b""), "cbf29ce484222325");
        assert_eq!(super::fnv1a_hex(b"a"), "af63dc4c8601ec8c");
        assert_eq!(super::fnv1a_hex(b"foobar"), "85944171f73967e8");
    }
}
