/* generated from cmake_example.ld.j2 by cpgdesign 0.1.0, do not edit */
/* thesis_sec26 (float): linker script of the bare-metal example, QEMU's mps2-an386 memory map (code in
   SSRAM1, data in SSRAM2/3): adjust MEMORY to your part. */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(thesis_sec26_example_reset)
SECTIONS
{
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
