//! The command line QEMU passes through semihosting
//! (`-semihosting-config enable=on,target=native,arg=WORD,…`), which
//! chooses what an image does under QEMU.
#![allow(unsafe_code)]

/// The semihosting command line into `buf`: its words (none without one).
fn words(buf: &mut [u8; 128]) -> impl Iterator<Item = &[u8]> {
    // SYS_GET_CMDLINE takes a block of two words, the buffer and its
    // length; the host writes the line and its length back.
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: a semihosting call with a pointer to a live two-word block
    // whose first word points to `buf` and second is its length; the host
    // writes at most that many bytes into `buf` and the length into the
    // block. Under QEMU with semihosting enabled the call returns.
    let r = unsafe {
        cortex_m_semihosting::syscall1(
            cortex_m_semihosting::nr::GET_CMDLINE,
            block.as_mut_ptr() as usize,
        )
    };
    let n = if r == 0 { block[1].min(buf.len()) } else { 0 };
    buf[..n]
        .split(|b| *b == b' ' || *b == 0)
        .filter(|w| !w.is_empty())
}

/// Whether the semihosting command line has the word `word`.
pub fn has_arg(word: &str) -> bool {
    let mut buf = [0u8; 128];
    let found = words(&mut buf).any(|w| w == word.as_bytes());
    found
}

/// The number `N` of a word `key=N` on the semihosting command line.
pub fn number(key: &str) -> Option<u32> {
    let mut buf = [0u8; 128];
    let k = key.as_bytes();
    let found = words(&mut buf).find_map(|w| {
        let v = w.strip_prefix(k)?.strip_prefix(b"=")?;
        v.iter().try_fold(0u32, |n, d| {
            d.is_ascii_digit()
                .then(|| n.checked_mul(10)?.checked_add((d - b'0') as u32))?
        })
    });
    found
}
