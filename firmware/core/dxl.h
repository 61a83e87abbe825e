/* Dynamixel Protocol 1.0 codec: instruction packets out, status packets in.
 *   instruction: FF FF id len ins p1..pN chk   len = N + 2
 *   status:      FF FF id len err p1..pN chk
 *   chk = ~(id + len + ins/err + sum(p)) */
#ifndef HS_DXL_H
#define HS_DXL_H

#include <stdbool.h>
#include <stdint.h>

#define HS_DXL_BROADCAST 0xFEu
#define HS_DXL_PING 0x01u
#define HS_DXL_READ 0x02u
#define HS_DXL_WRITE 0x03u
#define HS_DXL_SYNC_WRITE 0x83u

#define HS_DXL_ADDR_TORQUE_ENABLE 24u
#define HS_DXL_ADDR_GOAL_POSITION 30u
#define HS_DXL_ADDR_MOVING_SPEED 32u
#define HS_DXL_ADDR_PRESENT_POSITION 36u

#define HS_DXL_OVERHEAD 6u       /* FF FF id len ins chk */
#define HS_DXL_STATUS_MAX 72u    /* whole status packet kept for PASSTHROUGH_REPLY */

/* Generic instruction; returns the packet length, 0 if out is too small. */
uint8_t hs_dxl_instruction(uint8_t *out, uint8_t max, uint8_t id, uint8_t ins,
                           const uint8_t *params, uint8_t n);
uint8_t hs_dxl_ping(uint8_t *out, uint8_t max, uint8_t id);
uint8_t hs_dxl_read(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr, uint8_t len);
uint8_t hs_dxl_write(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr,
                     const uint8_t *data, uint8_t n);

/* SYNC_WRITE built in place, one servo at a time. */
typedef struct {
    uint8_t *out;
    uint8_t max;
    uint8_t pos;
    uint8_t data_len; /* L */
    bool overflow;
} hs_dxl_sync_t;

void hs_dxl_sync_begin(hs_dxl_sync_t *s, uint8_t *out, uint8_t max, uint8_t addr, uint8_t data_len);
/* The 7 header bytes of a broadcast SYNC_WRITE (FF FF FE len 83 addr L); one
 * definition for the generic builder and the bridge's streamed packets. */
static inline void hs_dxl_sync_header(uint8_t *out, uint8_t len, uint8_t addr, uint8_t data_len)
{
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = HS_DXL_BROADCAST;
    out[3] = len;
    out[4] = HS_DXL_SYNC_WRITE;
    out[5] = addr;
    out[6] = data_len;
}
void hs_dxl_sync_add(hs_dxl_sync_t *s, uint8_t id, const uint8_t *data);
/* Returns the packet length; 0 if it did not fit or holds no servo. */
uint8_t hs_dxl_sync_end(hs_dxl_sync_t *s);

/* Status parser: resyncs on FF FF, bounded buffer, checksum checked. */
typedef enum {
    HS_DXL_MORE = 0,     /* keep feeding */
    HS_DXL_STATUS_OK,    /* a packet with a good checksum is in the buffer */
    HS_DXL_STATUS_BAD_CHECKSUM,
} hs_dxl_result_t;

typedef struct {
    uint8_t pos;
    uint8_t sum;
    uint8_t pkt[HS_DXL_STATUS_MAX]; /* FF FF id len err params chk */
} hs_dxl_parser_t;

void hs_dxl_parser_reset(hs_dxl_parser_t *p);
hs_dxl_result_t hs_dxl_parser_rx(hs_dxl_parser_t *p, uint8_t byte);
/* True while a packet has begun (FF FF seen) but is not complete. */
static inline bool hs_dxl_parser_busy(const hs_dxl_parser_t *p) { return p->pos >= 2; }

/* Accessors, valid after HS_DXL_STATUS_OK or _BAD_CHECKSUM until the next rx. */
static inline uint8_t hs_dxl_status_id(const hs_dxl_parser_t *p) { return p->pkt[2]; }
static inline uint8_t hs_dxl_status_error(const hs_dxl_parser_t *p) { return p->pkt[4]; }
static inline const uint8_t *hs_dxl_status_params(const hs_dxl_parser_t *p) { return p->pkt + 5; }
static inline uint8_t hs_dxl_status_n_params(const hs_dxl_parser_t *p) { return (uint8_t)(p->pkt[3] - 2u); }
static inline uint8_t hs_dxl_status_len(const hs_dxl_parser_t *p) { return (uint8_t)(p->pkt[3] + 4u); }

#endif
