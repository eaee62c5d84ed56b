/* Whole-frame output ring (see txqueue.h). */
#include "txqueue.h"

void txq_init(txqueue *q)
{
    q->head = 0;
    q->used = 0;
}

int txq_push(txqueue *q, const uint8_t *data, size_t n)
{
    size_t i, tail;
    if (n > TXQ_CAPACITY - q->used) return -1;
    tail = (size_t)(q->head + q->used) % TXQ_CAPACITY;
    for (i = 0; i < n; i++) {
        q->buf[tail] = data[i];
        tail = tail + 1u == TXQ_CAPACITY ? 0u : tail + 1u;
    }
    q->used = (uint16_t)(q->used + n);
    return 0;
}

int txq_peek(const txqueue *q, uint8_t *b)
{
    if (q->used == 0) return 0;
    *b = q->buf[q->head];
    return 1;
}

void txq_drop_front(txqueue *q)
{
    if (q->used == 0) return;
    q->head = (uint16_t)(q->head + 1u == TXQ_CAPACITY ? 0u : q->head + 1u);
    q->used--;
}

size_t txq_used(const txqueue *q) { return q->used; }
