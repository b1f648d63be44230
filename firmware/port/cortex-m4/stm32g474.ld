/*
 * stm32g474.ld - the same image for an STM32G474xE board (Cortex-M4F, 170 MHz): 512 KiB flash at 0x08000000
 * (the boot alias maps it at 0 on reset), SRAM1+SRAM2 96 KiB contiguous at 0x20000000. The 32 KiB CCM SRAM at
 * 0x10000000 (zero wait states, also on the I-bus) is not used here; placing thmb_step's hot code there is
 * a possible optimisation, not measured. `make target` links this image too, to check that it fits; it is
 * not run (no board in CI). Flash wait states (4 at 170 MHz, with the ART accelerator) are the board
 * start-up code's job and are not set by this minimal image: configure FLASH_ACR and the clock tree before
 * measuring on a board (docs/benchmarks.md).
 *
 * SPDX-License-Identifier: MIT
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 96K
}

INCLUDE thmb_m4_sections.ld
