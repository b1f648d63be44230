/*
 * thmb_m4_sections.ld - output sections shared by mps2_an386.ld and stm32g474.ld (included after MEMORY).
 * Symbols for startup_m4.c: __data_load__/__data_start__/__data_end__, __bss_start__/__bss_end__,
 * __stack_top__, and __stack_limit__ (lowest stack address; the stack region is __stack_size__ bytes).
 * There is no heap: no .heap section, no end/_end symbol for _sbrk, so any malloc use fails to link.
 *
 * SPDX-License-Identifier: MIT
 */
ENTRY(Reset_Handler)

__stack_size__ = 16K;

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
        __data_start__ = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end__ = .;
    } > RAM AT > FLASH
    __data_load__ = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start__ = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end__ = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_limit__ = .;
        . = . + __stack_size__;
        . = ALIGN(8);
        __stack_top__ = .;
    } > RAM

}
