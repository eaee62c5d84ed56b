/*
 * A polled driver for the CMSDK APB UART0 (8N1, no FIFO: one byte each way).
 *
 * All data moves in the main loop: uart_try_get / uart_try_put never block. Interrupts only
 * wake the core from WFI: RX when a byte arrived, TX (enabled only while a byte waits) when the
 * transmitter freed up; their handlers just acknowledge them.
 */
#ifndef POSEAUG_QEMU_UART_H
#define POSEAUG_QEMU_UART_H

#include <stdint.h>

void uart_init(uint32_t baud);
/* 1 and the byte in *b when one was received, else 0. */
int uart_try_get(uint8_t *b);
/* 1 when the byte went into the transmitter, 0 when it is still busy with the previous one. */
int uart_try_put(uint8_t b);
/* Receive overruns seen so far (a byte arrived before the previous one was read). */
uint32_t uart_rx_overruns(void);

#endif /* POSEAUG_QEMU_UART_H */
