/* Sleeping when there is nothing to do, without missing a wake-up.
 * Every ISR starts with IDLE_ISR_ENTER(), which raises the BUSY pin and notes
 * that the main loop has something to do, or with IDLE_ISR_BUSY() when it
 * leaves the loop nothing (a byte moved between a ring and a UART): then the
 * CPU goes back to sleep without a pass. The host receiver (written out in
 * uart_host.c) raises BUSY and sets only idle_woken: a host byte, for which
 * the loop feeds the decoder and skips the rest of its pass. The main loop calls
 * idle_begin_pass() before it polls its sources and idle_sleep() after: if a
 * waking ISR ran in between, the loop goes round again instead of sleeping
 * on an unhandled event. */
#ifndef HS_IDLE_H
#define HS_IDLE_H

#include <stdint.h>

#include "pins.h"

extern volatile uint8_t idle_woken;
/* Set by every waking ISR but the host receiver: the loop owes a full pass
 * (bus, tick, host TX), and stops feeding host bytes to make it. */
extern volatile uint8_t idle_event;

#define IDLE_ISR_BUSY() hs_busy_on()
#define IDLE_ISR_ENTER()  \
    do {                  \
        hs_busy_on();     \
        idle_woken = 1;   \
        idle_event = 1;   \
    } while (0)

void idle_init(void);
static inline void idle_begin_pass(void) { idle_woken = 0; }
/* Idle-mode sleep (UARTs and timers keep running) until a waking ISR has run
 * since idle_begin_pass(). BUSY is low exactly while the CPU sleeps. */
void idle_sleep(void);

#endif
