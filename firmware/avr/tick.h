/* 1 kHz system tick on Timer0 (CTC, clk/64, OCR0 = 249). */
#ifndef HS_TICK_H
#define HS_TICK_H

#include <stdint.h>

void tick_init(void);
/* Milliseconds since the previous call (the ISR counter is one byte, so
 * reading it is atomic; call at least every 255 ms). */
uint8_t tick_take_ms(void);

#endif
