//! Little-endian field access on a fixed-size datagram buffer, driven by the layout table.
//!
//! Offsets are compile-time constants checked against the datagram size by the layout tests,
//! so indexing here cannot go out of bounds for a buffer of the right size.

use super::error::{CodecError, DatagramKind, FieldRef};
use super::layout::{Field, WireType, DATAGRAM_ID, PACKET_SIZE};

fn bytes<const W: usize>(buf: &[u8], offset: usize) -> [u8; W] {
    let mut b = [0u8; W];
    b.copy_from_slice(&buf[offset..offset + W]);
    b
}

// The assertion catches, in tests, a struct array whose type or length disagrees with the table.
fn element_offset(field: Field, ty: WireType, count: usize, index: usize) -> usize {
    debug_assert!(
        field.ty == ty && field.count == count,
        "{} misused",
        field.name
    );
    field.offset + index * ty.size()
}

fn finite(kind: DatagramKind, field: Field, index: usize, value: f32) -> Result<f32, CodecError> {
    if value.is_finite() {
        Ok(value)
    } else {
        let index = (field.count > 1).then_some(index);
        Err(CodecError::NonFinite {
            kind,
            field: FieldRef {
                name: field.name,
                index,
            },
            value,
        })
    }
}

/// Read access to a datagram whose size has been checked.
pub(crate) struct Reader<'a, const N: usize> {
    buf: &'a [u8; N],
    kind: DatagramKind,
}

impl<'a, const N: usize> Reader<'a, N> {
    /// Checks size, `datagramId` and `packetSize`, in that order, before any field is read.
    pub(crate) fn open(bytes: &'a [u8], kind: DatagramKind, id: u16) -> Result<Self, CodecError> {
        let buf: &[u8; N] = bytes.try_into().map_err(|_| CodecError::WrongLength {
            kind,
            expected: N,
            actual: bytes.len(),
        })?;
        let reader = Reader { buf, kind };
        let actual = reader.u16(DATAGRAM_ID);
        if actual != id {
            return Err(CodecError::WrongDatagramId {
                kind,
                expected: id,
                actual,
            });
        }
        let size = reader.u16(PACKET_SIZE);
        if usize::from(size) != N {
            return Err(CodecError::WrongPacketSize {
                kind,
                // N is 916 or 376, far below u16::MAX.
                expected: N as u16,
                actual: size,
            });
        }
        Ok(reader)
    }

    pub(crate) fn u16(&self, field: Field) -> u16 {
        u16::from_le_bytes(bytes(self.buf, element_offset(field, WireType::U16, 1, 0)))
    }

    pub(crate) fn u32(&self, field: Field) -> u32 {
        u32::from_le_bytes(bytes(self.buf, element_offset(field, WireType::U32, 1, 0)))
    }

    pub(crate) fn i32s<const M: usize>(&self, field: Field) -> [i32; M] {
        std::array::from_fn(|i| {
            i32::from_le_bytes(bytes(self.buf, element_offset(field, WireType::I32, M, i)))
        })
    }

    pub(crate) fn f32(&self, field: Field) -> Result<f32, CodecError> {
        let [v] = self.f32s::<1>(field)?;
        Ok(v)
    }

    pub(crate) fn f32s<const M: usize>(&self, field: Field) -> Result<[f32; M], CodecError> {
        let mut out = [0.0f32; M];
        for (i, slot) in out.iter_mut().enumerate() {
            let raw = bytes(self.buf, element_offset(field, WireType::F32, M, i));
            *slot = finite(self.kind, field, i, f32::from_le_bytes(raw))?;
        }
        Ok(out)
    }
}

/// Write access to a datagram buffer. Fields not written stay zero.
pub(crate) struct Writer<const N: usize> {
    buf: [u8; N],
    kind: DatagramKind,
}

impl<const N: usize> Writer<N> {
    /// Starts a datagram with its `packetSize` and `datagramId` already set.
    pub(crate) fn new(kind: DatagramKind, id: u16) -> Self {
        let mut w = Writer { buf: [0; N], kind };
        // N is 916 or 376, far below u16::MAX.
        w.u16(PACKET_SIZE, N as u16);
        w.u16(DATAGRAM_ID, id);
        w
    }

    fn put(&mut self, offset: usize, raw: &[u8]) {
        self.buf[offset..offset + raw.len()].copy_from_slice(raw);
    }

    pub(crate) fn u16(&mut self, field: Field, v: u16) {
        self.put(element_offset(field, WireType::U16, 1, 0), &v.to_le_bytes());
    }

    pub(crate) fn u32(&mut self, field: Field, v: u32) {
        self.put(element_offset(field, WireType::U32, 1, 0), &v.to_le_bytes());
    }

    pub(crate) fn i32s<const M: usize>(&mut self, field: Field, v: &[i32; M]) {
        for (i, x) in v.iter().enumerate() {
            self.put(element_offset(field, WireType::I32, M, i), &x.to_le_bytes());
        }
    }

    pub(crate) fn f32(&mut self, field: Field, v: f32) -> Result<(), CodecError> {
        self.f32s(field, &[v])
    }

    pub(crate) fn f32s<const M: usize>(
        &mut self,
        field: Field,
        v: &[f32; M],
    ) -> Result<(), CodecError> {
        for (i, &x) in v.iter().enumerate() {
            let x = finite(self.kind, field, i, x)?;
            self.put(element_offset(field, WireType::F32, M, i), &x.to_le_bytes());
        }
        Ok(())
    }

    /// The finished datagram.
    pub(crate) fn finish(self) -> [u8; N] {
        self.buf
    }
}

/// Copies a finished datagram into a caller's slice, which may be longer than the datagram.
pub(crate) fn copy_out<const N: usize>(
    kind: DatagramKind,
    datagram: &[u8; N],
    out: &mut [u8],
) -> Result<usize, CodecError> {
    let actual = out.len();
    let dst = out.get_mut(..N).ok_or(CodecError::BufferTooSmall {
        kind,
        expected: N,
        actual,
    })?;
    dst.copy_from_slice(datagram);
    Ok(N)
}
