/*
 * Reset and exceptions for the Cortex-M3: the vector table, the reset handler (copy .data from
 * flash, zero .bss, run main), and the two libc functions compilers emit for struct copies
 * (memcpy, memset): the image links no C library at all, so no heap can come with one.
 */
#include <stddef.h>
#include <stdint.h>

#include "semihost.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack; /* from mps2_an385.ld */

int main(void);
void reset_handler(void);
void default_handler(void);
void hardfault_handler(void);
void hardfault_c(uint32_t *frame);
void systick_irq(void);
void uart0_rx_irq(void);
void uart0_tx_irq(void);

#define IRQ_COUNT 32 /* the AN385 NVIC has 32 external interrupts */

typedef void (*vector)(void);
#define DH10 default_handler, default_handler, default_handler, default_handler, default_handler, \
             default_handler, default_handler, default_handler, default_handler, default_handler

/* Core exceptions, then IRQ 0 (UART0 RX) and IRQ 1 (UART0 TX); the rest are unused. */
__attribute__((section(".vectors"), used)) static const vector vectors[16 + IRQ_COUNT] = {
    (vector)(uintptr_t)&_estack, /* initial main stack pointer */
    reset_handler,
    default_handler,             /* NMI */
    hardfault_handler,
    default_handler,             /* MemManage */
    default_handler,             /* BusFault */
    default_handler,             /* UsageFault */
    0, 0, 0, 0,                  /* reserved */
    default_handler,             /* SVCall */
    default_handler,             /* DebugMonitor */
    0,                           /* reserved */
    default_handler,             /* PendSV */
    systick_irq,
    uart0_rx_irq,
    uart0_tx_irq,
    /* IRQs 2..31 */
    DH10, DH10, DH10,
};

void reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
    (void)main();
    for (;;) {
    }
}

/* An interrupt we never enable, or a fault: stop here (a real device's watchdog resets it). */
void default_handler(void)
{
    for (;;) {
    }
}

/* The stacked exception frame is r0, r1, r2, r3, r12, lr, pc, xpsr: find it (MSP or PSP, EXC_RETURN
   bit 2) and hand it to hardfault_c. */
__attribute__((naked)) void hardfault_handler(void)
{
    __asm volatile("tst lr, #4\n"
                   "ite eq\n"
                   "mrseq r0, msp\n"
                   "mrsne r0, psp\n"
                   "b hardfault_c\n");
}

/* A semihosting BKPT with nobody to answer it escalates to HardFault: skip it with r0 = -1 and
   remember that there is no semihosting. Anything else is a real fault. */
void hardfault_c(uint32_t *frame)
{
    const uint16_t *pc = (const uint16_t *)(uintptr_t)frame[6];
    if (*pc == 0xBEABu) { /* bkpt 0xab */
        semihost_mark_unavailable();
        frame[0] = 0xFFFFFFFFu;
        frame[6] += 2u;
        return;
    }
    default_handler();
}

void *memcpy(void *dst, const void *src, size_t n);
void *memset(void *dst, int c, size_t n);

void *memcpy(void *dst, const void *src, size_t n)
{
    uint8_t *d = dst;
    const uint8_t *s = src;
    while (n--) *d++ = *s++;
    return dst;
}

void *memset(void *dst, int c, size_t n)
{
    uint8_t *d = dst;
    while (n--) *d++ = (uint8_t)c;
    return dst;
}
