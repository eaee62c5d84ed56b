/*
 * Linker script of the emulated wearable on MPS2-AN385 (QEMU mps2-an385). The board has 4 MB
 * of SSRAM at each address below; we use what a typical Cortex-M3/M4 wearable MCU has, so the
 * link fails if the image would not fit one.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}

ENTRY(reset_handler)

_stack_size = 4K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    /* The generated motion table, apart so its size can be reported on its own. */
    .motion_table :
    {
        . = ALIGN(4);
        KEEP(*(.motion_table*))
        . = ALIGN(4);
    } > FLASH

    _sidata = LOADADDR(.data);
    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    /* No heap: nothing may grow towards the stack. */
    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        . = . + _stack_size;
        _estack = .;
    } > RAM

    /DISCARD/ : { *(.ARM.exidx*) *(.ARM.extab*) *(.comment) }
}
