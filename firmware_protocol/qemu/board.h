/*
 * The board: Arm MPS2 with the AN385 FPGA image (Cortex-M3 at 25 MHz), as QEMU's mps2-an385
 * models it. Only what the device application touches: the CMSDK APB UART0 and TIMER0, SysTick,
 * the NVIC enable/clear registers and the FPGA IO LEDs.
 *
 * Memory (AN385): 4 MB ZBT SSRAM1 at 0x00000000 holds the image (our "flash"), 4 MB ZBT
 * SSRAM2/3 at 0x20000000 the data. The linker script uses 256 KB / 64 KB of them, the budget of
 * a typical Cortex-M3/M4 wearable MCU, so the image would fit one.
 */
#ifndef POSEAUG_QEMU_BOARD_H
#define POSEAUG_QEMU_BOARD_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

#define BOARD_CPU_HZ 25000000u /* SYSCLK of the AN385 image; SysTick counts it (CLKSOURCE = 1) */

/* CMSDK APB UART0 (ARM DDI0479C, section 4.3) */
#define UART0_BASE 0x40004000u
#define UART_DATA(b) REG32((b) + 0x00u)
#define UART_STATE(b) REG32((b) + 0x04u)
#define UART_CTRL(b) REG32((b) + 0x08u)
#define UART_INTSTATUS(b) REG32((b) + 0x0Cu) /* write 1 to clear (INTCLEAR) */
#define UART_BAUDDIV(b) REG32((b) + 0x10u)
#define UART_STATE_TXFULL (1u << 0)
#define UART_STATE_RXFULL (1u << 1)
#define UART_STATE_TXOVERRUN (1u << 2)
#define UART_STATE_RXOVERRUN (1u << 3)
#define UART_CTRL_TX_EN (1u << 0)
#define UART_CTRL_RX_EN (1u << 1)
#define UART_CTRL_TX_INTEN (1u << 2)
#define UART_CTRL_RX_INTEN (1u << 3)
#define UART_INT_TX (1u << 0)
#define UART_INT_RX (1u << 1)
#define UART0_RX_IRQ 0u /* AN385 interrupt map: UART0 RX = IRQ 0, UART0 TX = IRQ 1 */
#define UART0_TX_IRQ 1u

/* CMSDK APB TIMER0 (DDI0479C, section 4.4): a 32-bit down-counter at the 25 MHz PCLK */
#define TIMER0_CTRL REG32(0x40000000u)
#define TIMER0_VALUE REG32(0x40000004u)
#define TIMER0_RELOAD REG32(0x40000008u)
#define TIMER_CTRL_ENABLE (1u << 0)

/* SysTick (ARMv7-M ARM, B3.3) */
#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define SYST_CSR_ENABLE (1u << 0)
#define SYST_CSR_TICKINT (1u << 1)
#define SYST_CSR_CLKSOURCE (1u << 2)

/* NVIC */
#define NVIC_ISER0 REG32(0xE000E100u)
#define NVIC_ICPR0 REG32(0xE000E280u)

/* FPGA IO (AN385 section 4.7): bit 0 of LED0 lights user LED 0; the identify command blinks it. */
#define FPGAIO_LED0 REG32(0x40028000u)

static inline void board_wfi(void) { __asm volatile("wfi" ::: "memory"); }
static inline void board_irq_enable(void) { __asm volatile("cpsie i" ::: "memory"); }
static inline void board_irq_disable(void) { __asm volatile("cpsid i" ::: "memory"); }

#endif /* POSEAUG_QEMU_BOARD_H */
