/*
 * The UART's output buffer: a byte ring that takes whole frames or nothing. A frame that does
 * not fit is not sent (the caller counts it in status.tx_dropped), so the host never gets half
 * a frame glued to the next one. Static storage, no heap.
 */
#ifndef POSEAUG_QEMU_TXQUEUE_H
#define POSEAUG_QEMU_TXQUEUE_H

#include <stddef.h>
#include <stdint.h>

/* ~7 six-sensor IMU frames (146 B on the wire): 0.1 s of stream at 60 Hz if the line stalls. */
#define TXQ_CAPACITY 1024u

typedef struct {
    uint8_t buf[TXQ_CAPACITY];
    uint16_t head; /* next byte to send */
    uint16_t used;
} txqueue;

void txq_init(txqueue *q);
/* 0 when all n bytes were queued, -1 (nothing queued) when they do not fit. */
int txq_push(txqueue *q, const uint8_t *data, size_t n);
/* 1 and the next byte in *b, or 0 when empty; txq_drop_front removes it after it went out. */
int txq_peek(const txqueue *q, uint8_t *b);
void txq_drop_front(txqueue *q);
size_t txq_used(const txqueue *q);

#endif /* POSEAUG_QEMU_TXQUEUE_H */
