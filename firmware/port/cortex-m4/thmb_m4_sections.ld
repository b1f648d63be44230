/*
 * thmb_m4_sections.ld - output sections shared by mps2_an386.ld and stm32g474.ld (included after MEMORY).
 * Symbols for startup_m4.c: thmb_data_load/thmb_data_start/thmb_data_end, thmb_bss_start/thmb_bss_end,
 * thmb_stack_top, and thmb_stack_limit (lowest stack address; the stack region is thmb_stack_size bytes).
 * There is no heap: no .heap section, no end/_end symbol for _sbrk, so any malloc use fails to link.
 *
 * SPDX-License-Identifier: MIT
 */
ENTRY(Reset_Handler)

thmb_stack_size = 16K;

SECTIONS
{
    .text :
    {
        KEEP(*(.isr_vector))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    .data :
    {
        . = ALIGN(4);
        thmb_data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        thmb_data_end = .;
    } > RAM AT > FLASH
    thmb_data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        thmb_bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        thmb_bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        thmb_stack_limit = .;
        . = . + thmb_stack_size;
        . = ALIGN(8);
        thmb_stack_top = .;
    } > RAM

}
