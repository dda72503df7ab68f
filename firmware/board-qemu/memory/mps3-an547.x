/* QEMU mps3-an547 (Cortex-M55, SSE-300), Secure state: code in the 512 KiB ITCM's Secure
   alias (0x10000000), data in the 512 KiB DTCM's (0x30000000). The measurement program
   (about 230 KB) fits the ITCM; an imported policy's weights would not. The `pil` program's
   policy buffer (an uploaded policy, up to the modelled part's 1 MiB less the program's
   own RAM) goes in the 2 MiB SRAM's Secure alias (0x11000000). */
MEMORY
{
  FLASH  : ORIGIN = 0x10000000, LENGTH = 512K
  RAM    : ORIGIN = 0x30000000, LENGTH = 512K
  POLICY : ORIGIN = 0x11000000, LENGTH = 2M
}

/* After the last section, so that no symbol of cortex-m-rt's script (the .bss bounds, the
   stack's end) reads the location counter in this region. Not zeroed at boot: the `pil`
   program clears it. */
SECTIONS
{
  .policy (NOLOAD) : ALIGN(4)
  {
    *(.policy .policy.*);
    . = ALIGN(4);
  } > POLICY
} INSERT AFTER .got;
