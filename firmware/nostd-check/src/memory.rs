//! What the firmware needs of memory, measured from the inside: the stack by painting it,
//! the static memory from this executable's own program headers.
//!
//! Stack painting: fill a region below the stack pointer with a pattern, run the code,
//! and find the lowest byte that no longer holds it. Paint and scan are `rep stos`/`repe
//! scas` with rsp moved down to the region's bottom meanwhile, so every access is above
//! the stack pointer (within the stack's mapping as the kernel and tools grow it), and
//! nothing live is in the region: the ABI leaves memory below rsp (past a leaf's
//! 128-byte red zone) to whoever comes next. The figure is the deepest byte *written*:
//! space a frame reserves and never writes is not seen (stack probes write one word per
//! 4 KiB page of a large frame).

use core::arch::asm;
use core::ptr;

const PATTERN: u64 = 0xA55A_C33C_A55A_C33C;

/// Skipped below the painter's stack pointer: its red zone and then some.
const GAP: usize = 256;

/// Room left for the arguments, the environment and the auxiliary vector above the
/// initial stack pointer, which count against the stack limit too.
const ARGS_ROOM: usize = 256 * 1024;

/// The current stack pointer.
#[inline(always)]
pub fn stack_pointer() -> usize {
    let sp: usize;
    // SAFETY: reads a register; no memory, stack or flags touched.
    unsafe { asm!("mov {}, rsp", out(reg) sp, options(nomem, nostack, preserves_flags)) };
    sp
}

/// The main thread's stack: where it started and how far it may grow.
#[derive(Clone, Copy, Debug)]
pub struct Stack {
    /// The stack pointer the kernel started the process with.
    pub initial_sp: usize,
    /// The soft stack limit, bytes.
    pub limit: usize,
}

/// A painted region, [bottom, top).
#[derive(Clone, Copy, Debug)]
pub struct Painted {
    bottom: usize,
    top: usize,
}

/// The painting would take the stack past its limit.
#[derive(Clone, Copy, Debug)]
pub struct TooDeep;

/// Every painted byte was overwritten: the code went deeper than the region.
#[derive(Clone, Copy, Debug)]
pub struct Overflow;

impl Stack {
    /// Paints `bytes` below the caller's frame (never inlined, so the caller's frame lies
    /// above this function's stack pointer).
    #[inline(never)]
    pub fn paint(&self, bytes: usize) -> Result<Painted, TooDeep> {
        let top = (stack_pointer() - GAP) & !7;
        let bottom = top - bytes;
        if self.initial_sp - bottom + ARGS_ROOM > self.limit {
            return Err(TooDeep);
        }
        // SAFETY: [bottom, top) is unused stack below this function's frame and red zone,
        // within the limit checked above; rsp is moved to its bottom while it is filled
        // (so no signal or tool sees writes below rsp) and restored. Direction flag clear
        // by the ABI: `rep stosq` fills upward.
        unsafe {
            asm!(
                "mov {saved}, rsp",
                "mov rsp, rdi",
                "rep stosq",
                "mov rsp, {saved}",
                saved = out(reg) _,
                inout("rdi") bottom => _,
                inout("rcx") bytes / 8 => _,
                in("rax") PATTERN,
            );
        }
        Ok(Painted { bottom, top })
    }
}

impl Painted {
    /// The lowest address written since the paint, `None` if none was.
    pub fn deepest(&self) -> Result<Option<usize>, Overflow> {
        let (after, word, same): (usize, u64, u8);
        // SAFETY: reads only the region `Stack::paint` filled (so mapped), now below every
        // live frame; rsp is moved to its bottom meanwhile and restored. `repe scasq` stops
        // one word past the first that differs from the pattern (ZF clear), or at the top
        // with ZF set.
        unsafe {
            asm!(
                "mov {saved}, rsp",
                "mov rsp, rdi",
                "repe scasq",
                "sete {same}",
                "mov {word}, qword ptr [rdi - 8]",
                "mov rsp, {saved}",
                saved = out(reg) _,
                same = out(reg_byte) same,
                word = out(reg) word,
                inout("rdi") self.bottom => after,
                inout("rcx") (self.top - self.bottom) / 8 => _,
                in("rax") PATTERN,
                options(readonly),
            );
        }
        if same != 0 {
            return Ok(None);
        }
        let at = after - 8;
        if at == self.bottom {
            return Err(Overflow);
        }
        // Little-endian: the word's lowest changed byte is its lowest changed bit's.
        Ok(Some(at + ((word ^ PATTERN).trailing_zeros() / 8) as usize))
    }
}

const PT_LOAD: u32 = 1;
const PT_GNU_RELRO: u32 = 0x6474_e552;
const PF_W: u32 = 2;

unsafe extern "C" {
    /// The ELF header of this executable, as mapped (defined by the linker).
    static __ehdr_start: u8;
}

/// `N` bytes at `offset` into this executable's mapped ELF header.
///
/// # Safety
///
/// `offset..offset + N` lies within the ELF header or the program header table.
unsafe fn mapped<const N: usize>(offset: usize) -> [u8; N] {
    let at = (&raw const __ehdr_start).addr() + offset;
    let mut bytes = [0; N];
    for (i, b) in bytes.iter_mut().enumerate() {
        // SAFETY: by the caller's promise the byte is in the header or the program header
        // table, which the first PT_LOAD segment maps read-only for the process's lifetime.
        // Volatile, as for any memory that is no Rust allocation (the linker's symbol names
        // one byte of it).
        *b = unsafe { ptr::with_exposed_provenance::<u8>(at + i).read_volatile() };
    }
    bytes
}

/// Static memory of this executable, bytes, from the program headers it was loaded with
/// (`None`: not ELF64's): the writable segments less the part made read-only after
/// relocation (RELRO: .data.rel.ro, .got, .dynamic; plain .rodata, flash, in a static
/// build), so .data and .bss with their alignment padding.
pub fn static_memory() -> Option<u64> {
    // SAFETY: the ELF64 header is 64 bytes.
    let header: [u8; 64] = unsafe { mapped(0) };
    let u16_at = |b: &[u8], o: usize| u16::from_le_bytes([b[o], b[o + 1]]);
    let u32_at = |b: &[u8], o: usize| u32::from_le_bytes(core::array::from_fn(|i| b[o + i]));
    let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(core::array::from_fn(|i| b[o + i]));
    let (phoff, phentsize, phnum) = (u64_at(&header, 32), u16_at(&header, 54), u16_at(&header, 56));
    let (mut writable, mut relro) = (0, 0);
    // An ELF64 program header is 56 bytes; `e_phentsize` says so, or this is no ELF64.
    if phentsize != 56 {
        return None;
    }
    for i in 0..usize::from(phnum) {
        // SAFETY: entry `i < e_phnum` of the table at `e_phoff`, `e_phentsize` = 56 bytes
        // each.
        let ph: [u8; 56] = unsafe { mapped(phoff as usize + i * 56) };
        let (kind, flags, memsz) = (u32_at(&ph, 0), u32_at(&ph, 4), u64_at(&ph, 40));
        if kind == PT_LOAD && flags & PF_W != 0 {
            writable += memsz;
        } else if kind == PT_GNU_RELRO {
            relro += memsz;
        }
    }
    Some(writable.saturating_sub(relro))
}
