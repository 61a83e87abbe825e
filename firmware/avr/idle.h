/* Sleeping when there is nothing to do, without missing a wake-up.
 * Every ISR starts with IDLE_ISR_ENTER(): it raises the BUSY pin and notes
 * that something happened. The main loop calls idle_begin_pass() before it
 * polls its sources and idle_sleep() after: if any ISR ran in between, the
 * loop goes round again instead of sleeping on an unhandled event. */
#ifndef HS_IDLE_H
#define HS_IDLE_H

#include <stdint.h>

#include "pins.h"

extern volatile uint8_t idle_woken;

#define IDLE_ISR_ENTER() \
    do {                 \
        hs_busy_on();    \
        idle_woken = 1;  \
    } while (0)

void idle_init(void);
static inline void idle_begin_pass(void) { idle_woken = 0; }
/* Idle-mode sleep (UARTs and timers keep running) unless an ISR ran since
 * idle_begin_pass(). BUSY is low exactly while the CPU sleeps. */
void idle_sleep(void);

#endif
