/* QEMU mps2-an505 (Cortex-M33, SSE-200): the core boots in the Secure state with the SAU
   off, so every access is Secure. Code in the Secure alias of the 4 MiB SSRAM1 (0x10000000,
   where the reset vector table is), data in the Secure alias of SSRAM2+3 (0x38000000). The
   small SRAM at 0x30000000 is one 32 KiB bank: too small for the board's stack. */
MEMORY
{
  FLASH : ORIGIN = 0x10000000, LENGTH = 4M
  RAM   : ORIGIN = 0x38000000, LENGTH = 4M
}

/* The `pil` program's policy buffer (section .policy, sized from the modelled part's SRAM,
   firmware::link::session::policy_capacity): in RAM after .bss, zeroed with it. */
SECTIONS
{
  .policy (NOLOAD) : ALIGN(4)
  {
    *(.policy .policy.*);
    . = ALIGN(4);
  } > RAM
} INSERT AFTER .bss;
