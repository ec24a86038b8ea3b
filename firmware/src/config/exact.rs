//! Fixed-length arrays read with their length checked: serde's own `[T; N]` impl reads N
//! elements and leaves the rest unread, and the TOML reader then drops them, so
//! `home = [..7 values.., 99.0, "junk"]` would pass. Use these as
//! `#[serde(deserialize_with = "crate::config::exact::array")]` (or `matrix`, `vector`,
//! `option_array`) on every fixed-length field a file gives. The error is serde's own,
//! `invalid length 9, expected an array of length 7`, with the true count.

use core::fmt;
use core::marker::PhantomData;

use nalgebra::SVector;
use serde::de::{self, Deserialize, Deserializer, IgnoredAny, SeqAccess, Visitor};

/// Extra elements are counted up to this many past N to report the length; a longer
/// array reads as this length (the bound on the counting loop).
const MAX_COUNTED_EXTRA: usize = 1 << 16;

/// `[T; N]` from a sequence of exactly N elements.
pub fn array<'de, D, T, const N: usize>(deserializer: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    // A tuple, as serde's own arrays: binary formats (the logs' postcard) write no length.
    deserializer.deserialize_tuple(N, ExactVisitor::<T, N>(PhantomData))
}

/// `Option<[T; N]>`: absent is `None`, present must have exactly N elements. Through
/// serde's own `Option`, so that a binary format reads the tag it wrote.
pub fn option_array<'de, D, T, const N: usize>(deserializer: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    Ok(Option::<Exact<T, N>>::deserialize(deserializer)?.map(|e| e.0))
}

/// `[[T; M]; N]` from N rows of exactly M elements each.
pub fn matrix<'de, D, T, const M: usize, const N: usize>(deserializer: D) -> Result<[[T; M]; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    let rows: [Exact<T, M>; N] = array(deserializer)?;
    Ok(rows.map(|r| r.0))
}

/// A nalgebra column vector from a sequence of exactly N elements (nalgebra's own impl
/// names the wrong length when there are too many).
pub fn vector<'de, D, const N: usize>(deserializer: D) -> Result<SVector<f64, N>, D::Error>
where
    D: Deserializer<'de>,
{
    array::<D, f64, N>(deserializer).map(SVector::from)
}

struct ExactVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Visitor<'de> for ExactVisitor<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of length {N}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut out = [T::default(); N];
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        let mut extra = 0;
        while extra < MAX_COUNTED_EXTRA && seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(de::Error::invalid_length(N + extra, &self));
        }
        Ok(out)
    }
}

/// `[T; N]` read exactly, as a type: for a field whose type wraps the array (such as
/// `toml::Spanned<Exact<f64, 3>>`) and for the rows of [`matrix`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exact<T, const N: usize>(pub [T; N]);

impl<T: Copy + Default, const N: usize> Default for Exact<T, N> {
    fn default() -> Self {
        Exact([T::default(); N])
    }
}

impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Deserialize<'de> for Exact<T, N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        array(deserializer).map(Exact)
    }
}
