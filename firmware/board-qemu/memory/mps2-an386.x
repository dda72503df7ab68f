/* QEMU mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7), which map the same SSRAM:
   4 MiB SSRAM1 at 0x0 holds the code (our "flash"), 4 MiB SSRAM2/3 at 0x20000000 the data.
   A real part has far less: the wcet report gives the bytes used, to compare with e.g. an
   STM32F4's 1 MiB flash / 192 KiB RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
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
