#include "bus_timer.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "idle.h"

#define BUS_TIMER_PRESCALE 64u
#define BUS_TIMER_US_PER_COUNT (BUS_TIMER_PRESCALE / (F_CPU / 1000000u))
#define BUS_TIMER_RUN ((1u << WGM12) | (1u << CS11) | (1u << CS10)) /* CTC on OCR1A, clk/64 */
#if F_CPU % 1000000u != 0 || BUS_TIMER_PRESCALE % (F_CPU / 1000000u) != 0
#error "bus timer needs a whole number of microseconds per count"
#endif

static volatile bool expired;

ISR(TIMER1_COMPA_vect)
{
    IDLE_ISR_ENTER();
    TCCR1B = 0;
    expired = true;
}

void bus_timer_init(void)
{
    TCCR1B = 0;
    TCCR1A = 0;
    TIMSK |= (uint8_t)(1u << OCIE1A);
}

void bus_timer_start(uint16_t timeout_us)
{
    uint16_t counts = (uint16_t)((timeout_us + (BUS_TIMER_US_PER_COUNT - 1u)) / BUS_TIMER_US_PER_COUNT);
    if (counts == 0)
        counts = 1;
    TCCR1B = 0;
    TCNT1 = 0;
    OCR1A = counts - 1u; /* CTC: the match flag rises OCR1A + 1 counts after start */
    TIFR = (uint8_t)(1u << OCF1A); /* write-one-to-clear; other flags untouched */
    expired = false;
    TCCR1B = BUS_TIMER_RUN;
}

void bus_timer_stop(void)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        TCCR1B = 0;
        TIFR = (uint8_t)(1u << OCF1A);
        expired = false;
    }
}

bool bus_timer_take_expired(void)
{
    bool e;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        e = expired;
        expired = false;
    }
    return e;
}
