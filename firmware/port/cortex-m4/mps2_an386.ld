/*
 * mps2_an386.ld - linker script of the profiling image for QEMU's mps2-an386 (ARM MPS2 FPGA board, AN386
 * Cortex-M4 image): 4 MiB ZBT SSRAM1 at 0x00000000 used as "flash" (code, read-only data, the .data load
 * image; the vector table sits at 0, where the core fetches it on reset), 4 MiB SSRAM2/3 at 0x20000000 as RAM,
 * stack at the top of RAM growing down.
 *
 * On a board with flash and SRAM (e.g. an STM32G474: 512 KiB flash at 0x08000000, 96 KiB SRAM at 0x20000000,
 * 32 KiB CCM SRAM at 0x10000000) only the MEMORY block changes: see stm32g474.ld. Keeping .data in a separate
 * region here (LMA in "flash", VMA in RAM) exercises the startup's .data copy on the emulator as on a board.
 *
 * SPDX-License-Identifier: MIT
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

INCLUDE thmb_m4_sections.ld
