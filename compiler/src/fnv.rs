//! FNV-1a, 64 bit: identification of texts and values (bank provenance,
//! run identifiers, memo keys), not security.

/// An FNV-1a hasher.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf29ce484222325)
    }
}

impl Fnv1a {
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
    pub fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
    pub fn finish(self) -> u64 {
        self.0
    }
}

/// FNV-1a of `text`, in hex (16 digits).
pub fn hex(text: &str) -> String {
    let mut h = Fnv1a::default();
    h.bytes(text.as_bytes());
    format!("{:016x}", h.finish())
}

#[cfg(test)]
mod tests {
    /// The published test vectors of FNV-1a 64.
    #[test]
    fn reference_values() {
        assert_eq!(super::hex(""), "cbf29ce484222325");
        assert_eq!(super::hex("a"), "af63dc4c8601ec8c");
        assert_eq!(super::hex("foobar"), "85944171f73967e8");
    }
}
