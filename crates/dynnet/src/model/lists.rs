//! The model file's lists of channels and names, read in place: a list is
//! a borrowed slice of the file, decoded one item at a time, so reading a
//! model's metadata costs no RAM beyond one item (an MCU reads it from
//! flash without an allocator).

use super::{Channel, LoadError};

/// Where a list's items are.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Repr<'a> {
    /// Postcard items after the count.
    Wire(&'a [u8]),
    /// Version 1: comma-separated names.
    Names(&'a str),
}

/// The channels of a model (inputs or outputs), in order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Channels<'a> {
    repr: Repr<'a>,
    len: usize,
}

/// The names of a state-space model's states, in order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Names<'a> {
    items: &'a [u8],
    len: usize,
}

/// Splits a postcard sequence (count, then items) off the front of
/// `bytes`, checking that it has `count` items of type `T`.
fn wire_list<'a, T: serde::Deserialize<'a>>(
    bytes: &'a [u8],
) -> Result<(&'a [u8], usize), LoadError> {
    let (count, items) =
        postcard::take_from_bytes::<u32>(bytes).map_err(|_| LoadError::Malformed)?;
    let mut rest = items;
    for _ in 0..count {
        let (_, r) = postcard::take_from_bytes::<T>(rest).map_err(|_| LoadError::Malformed)?;
        rest = r;
    }
    if !rest.is_empty() {
        return Err(LoadError::Malformed);
    }
    Ok((items, count as usize))
}

impl<'a> Channels<'a> {
    /// The list encoded in `bytes` (a postcard sequence of [`Channel`]),
    /// each item checked to decode.
    pub(crate) fn from_wire(bytes: &'a [u8]) -> Result<Self, LoadError> {
        let (items, len) = wire_list::<Channel<'a>>(bytes)?;
        Ok(Channels {
            repr: Repr::Wire(items),
            len,
        })
    }

    /// Version 1's comma-separated names (no units, no ranges).
    pub(crate) fn from_names(s: &'a str) -> Self {
        let len = if s.is_empty() {
            0
        } else {
            s.split(',').count()
        };
        Channels {
            repr: Repr::Names(s),
            len,
        }
    }

    /// Number of channels.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The channels in order.
    pub fn iter(&self) -> ChannelIter<'a> {
        ChannelIter {
            repr: self.repr,
            left: self.len,
        }
    }

    /// Channel `i`, if there is one.
    pub fn get(&self, i: usize) -> Option<Channel<'a>> {
        self.iter().nth(i)
    }

    /// Whether the names are exactly `names`, in order.
    pub fn names_are(&self, names: &[&str]) -> bool {
        self.len == names.len() && self.iter().zip(names).all(|(c, n)| c.name == *n)
    }
}

impl<'a> IntoIterator for &Channels<'a> {
    type Item = Channel<'a>;
    type IntoIter = ChannelIter<'a>;
    fn into_iter(self) -> ChannelIter<'a> {
        self.iter()
    }
}

/// Iterator over [`Channels`].
#[derive(Clone, Debug)]
pub struct ChannelIter<'a> {
    repr: Repr<'a>,
    left: usize,
}

impl<'a> Iterator for ChannelIter<'a> {
    type Item = Channel<'a>;
    fn next(&mut self) -> Option<Channel<'a>> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        match &mut self.repr {
            Repr::Wire(b) => {
                // Checked when the list was made.
                let (c, rest) = postcard::take_from_bytes::<Channel<'a>>(b).ok()?;
                *b = rest;
                Some(c)
            }
            Repr::Names(s) => {
                let (name, rest) = s.split_once(',').unwrap_or((s, ""));
                *s = rest;
                Some(Channel::named(name))
            }
        }
    }
}

impl<'a> Names<'a> {
    /// The list encoded in `bytes` (a postcard sequence of strings).
    pub(crate) fn from_wire(bytes: &'a [u8]) -> Result<Self, LoadError> {
        let (items, len) = wire_list::<&'a str>(bytes)?;
        Ok(Names { items, len })
    }

    /// No names (version 1 files, the network).
    pub(crate) const fn empty() -> Self {
        Names { items: &[], len: 0 }
    }

    /// Number of names.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The names in order.
    pub fn iter(&self) -> NameIter<'a> {
        NameIter {
            items: self.items,
            left: self.len,
        }
    }
}

impl<'a> IntoIterator for &Names<'a> {
    type Item = &'a str;
    type IntoIter = NameIter<'a>;
    fn into_iter(self) -> NameIter<'a> {
        self.iter()
    }
}

/// Iterator over [`Names`].
#[derive(Clone, Debug)]
pub struct NameIter<'a> {
    items: &'a [u8],
    left: usize,
}

impl<'a> Iterator for NameIter<'a> {
    type Item = &'a str;
    fn next(&mut self) -> Option<&'a str> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let (s, rest) = postcard::take_from_bytes::<&'a str>(self.items).ok()?;
        self.items = rest;
        Some(s)
    }
}
