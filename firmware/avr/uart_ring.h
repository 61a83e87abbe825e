/* The receive rings both UART drivers share the shape of (uart_bus.c,
 * uart_host.c): a power-of-two buffer, free-running 8-bit indices, count =
 * head - tail; the receive ISR (hand-written) alone writes head, the main
 * loop alone tail, and a byte load or store is atomic. Peek and consume are
 * inline: the main loop asks on every pass, and the calls cost it as much as
 * the work (firmware/sim/profile.py). */
#ifndef HS_UART_RING_H
#define HS_UART_RING_H

#include <stdint.h>

/* Keeps buffer accesses on the right side of the index that publishes them. */
#define UART_RING_BARRIER() __asm__ __volatile__("" ::: "memory")

/* The received bytes that lie contiguous from the oldest (the rest, past the
 * ring's end, comes on the next call); *bytes points at them. */
static inline uint8_t uart_ring_peek(uint8_t *buf, uint8_t size, volatile uint8_t *head,
                                     volatile uint8_t *tail, const uint8_t **bytes)
{
    uint8_t t = *tail;
    uint8_t n = (uint8_t)(*head - t);
    uint8_t at = t & (uint8_t)(size - 1u);
    uint8_t to_end = (uint8_t)(size - at);
    UART_RING_BARRIER(); /* the bytes after the index that published them */
    *bytes = &buf[at];
    return n < to_end ? n : to_end;
}

static inline void uart_ring_consume(volatile uint8_t *tail, uint8_t n)
{
    UART_RING_BARRIER(); /* done with the bytes before handing their slots back */
    *tail = (uint8_t)(*tail + n);
}

#endif
