// fsr_board: an Arduino Uno streams its FSR readings (A0..A2, optionally a load cell on A3)
// as framed ASCII lines at a fixed rate. Frame format and wiring: ../README.md.
//
//   board -> host  $<body>*<CRC-16/CCITT-FALSE of body, 4 upper-case hex>\n
//     $B,fsr_board,<version>,<rate_hz>,<channels>  banner, at reset and on "V"
//     $D,<seq>,<t_us>,<a0>,<a1>,<a2>[,<a3>]        one sample
//     $T,<t_us>                                    a time beacon (after "K<hz>", hz > 0)
//     $P,<t_us>,<seq>  $R,<hz>  $S,<0|1>  $C,<n>  $K,<hz>  $E,<what>   replies
//   host -> board  R<hz>\n  S0\n  S1\n  C3\n  C4\n  K<hz>\n  P\n  V\n
//
// Plain Arduino C++: builds with the Arduino IDE, arduino-cli, or ../build.py.

#include <Arduino.h>
#include <util/crc16.h>

static const char FW_VERSION[] = "1.1.0";  // 1.1.0: time beacons (K<hz>, $T)
static const unsigned long BAUD = 115200UL;
static const unsigned int DEFAULT_RATE_HZ = 100;
// 200 Hz x a 50-byte worst-case 4-channel frame is 10 kB/s, under 115200 baud's 11.5 kB/s.
static const unsigned int MAX_RATE_HZ = 200;
static const uint8_t PINS[4] = {A0, A1, A2, A3};
static const unsigned int MAX_BEACON_HZ = 1000;
// The longest beacon, $T,4294967295*XXXX\n, is 19 bytes: 1.65 ms at 115200 baud. A beacon is
// only sent if it is out before the next sample is due, so it never delays one.
static const unsigned long BEACON_WIRE_US = 1700;

static unsigned int rateHz = DEFAULT_RATE_HZ;
static unsigned long periodUs = 1000000UL / DEFAULT_RATE_HZ;
static unsigned long nextDueUs = 0;  // absolute deadline: no drift from loop jitter
static unsigned long seq = 0;
static uint8_t channels = 3;
static bool streaming = true;  // stream from reset so the Serial Plotter works out of the box
static unsigned int beaconHz = 0;  // off from reset: a host that never asks sees no beacon
static unsigned long beaconGapUs = 0;
static unsigned long lastBeaconUs = 0;

static char cmd[16];
static uint8_t cmdLen = 0;
static bool cmdOverflow = false;

// ---- framing ---------------------------------------------------------------------------

static char body[64];
static uint8_t bodyLen = 0;

static void bodyStart(char kind) {
  body[0] = kind;
  bodyLen = 1;
}

static void bodyText(const char *s) {
  body[bodyLen++] = ',';
  while (*s && bodyLen < sizeof(body) - 1) body[bodyLen++] = *s++;
}

static void bodyNum(unsigned long v) {
  char digits[11];
  ultoa(v, digits, 10);
  bodyText(digits);
}

// A time stamp, formatted in the same time whatever its value: ultoa() takes longer the more
// digits a number has, so a beacon's micros() would leave later each time it gains a digit (in
// simavr, 80 us at 1 s), a step in the host's clock-fit floor. Ten digits are always worked
// out, by subtracting powers of ten, and the leading zeros are then left out.
static void bodyStamp(unsigned long v) {
  static const unsigned long POWERS[10] = {1000000000UL, 100000000UL, 10000000UL, 1000000UL,
                                           100000UL, 10000UL, 1000UL, 100UL, 10UL, 1UL};
  char digits[11];
  uint8_t start = 9;  // the first digit that is not a leading zero (the last one always counts)
  for (uint8_t i = 0; i < 10; i++) {
    char d = '0';
    for (uint8_t k = 0; k < 9; k++) {
      bool fits = v >= POWERS[i];
      v -= fits ? POWERS[i] : 0;
      d += fits;
    }
    digits[i] = d;
    if (d != '0' && i < start) start = i;
  }
  digits[10] = 0;
  bodyText(digits + start);
}

static void bodySend() {
  uint16_t crc = 0xFFFF;  // CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection
  for (uint8_t i = 0; i < bodyLen; i++) crc = _crc_xmodem_update(crc, (uint8_t)body[i]);
  static const char HEX_DIGITS[] = "0123456789ABCDEF";
  char tail[7] = {'*', HEX_DIGITS[(crc >> 12) & 0xF], HEX_DIGITS[(crc >> 8) & 0xF],
                  HEX_DIGITS[(crc >> 4) & 0xF], HEX_DIGITS[crc & 0xF], '\n', 0};
  Serial.write('$');
  Serial.write((const uint8_t *)body, bodyLen);
  Serial.write((const uint8_t *)tail, 6);
}

static void sendBanner() {
  bodyStart('B');
  bodyText("fsr_board");
  bodyText(FW_VERSION);
  bodyNum(rateHz);
  bodyNum(channels);
  bodySend();
}

static void sendReply(char kind, unsigned long value) {
  bodyStart(kind);
  bodyNum(value);
  bodySend();
}

static void sendError(const char *what) {
  bodyStart('E');
  bodyText(what);
  bodySend();
}

// ---- commands --------------------------------------------------------------------------

static bool parseNumber(const char *s, unsigned long *out) {
  if (*s == 0) return false;
  unsigned long v = 0;
  for (; *s; s++) {
    if (*s < '0' || *s > '9' || v > 100000UL) return false;
    v = v * 10 + (unsigned long)(*s - '0');
  }
  *out = v;
  return true;
}

static void handleCommand() {
  unsigned long v = 0;
  bool hasNumber = parseNumber(cmd + 1, &v);
  switch (cmd[0]) {
    case 'R':
      if (!hasNumber || v < 1 || v > MAX_RATE_HZ) return sendError("rate");
      rateHz = (unsigned int)v;
      periodUs = 1000000UL / rateHz;
      nextDueUs = micros();
      return sendReply('R', rateHz);
    case 'S':
      if (!hasNumber || v > 1) return sendError("stream");
      streaming = (v == 1);
      nextDueUs = micros();
      return sendReply('S', streaming ? 1 : 0);
    case 'C':
      if (!hasNumber || v < 3 || v > 4) return sendError("channels");
      channels = (uint8_t)v;
      return sendReply('C', channels);
    case 'K':
      if (!hasNumber || v > MAX_BEACON_HZ) return sendError("beacon");
      beaconHz = (unsigned int)v;
      beaconGapUs = beaconHz ? 1000000UL / beaconHz : 0;
      lastBeaconUs = micros() - beaconGapUs;
      return sendReply('K', beaconHz);
    case 'P':
      bodyStart('P');
      bodyNum(micros());
      bodyNum(seq);
      return bodySend();
    case 'V':
      return sendBanner();
    default:
      return sendError("command");
  }
}

static void pollCommands() {
  while (Serial.available() > 0) {
    char c = (char)Serial.read();
    if (c == '\n' || c == '\r') {
      if (cmdOverflow) sendError("long");
      else if (cmdLen > 0) {
        cmd[cmdLen] = 0;
        handleCommand();
      }
      cmdLen = 0;
      cmdOverflow = false;
    } else if (cmdLen < sizeof(cmd) - 1) {
      cmd[cmdLen++] = c;
    } else {
      cmdOverflow = true;
    }
  }
}

// ---- sampling --------------------------------------------------------------------------

static void sample() {
  unsigned long t = micros();
  bodyStart('D');
  bodyNum(seq);
  bodyNum(t);
  for (uint8_t i = 0; i < channels; i++) bodyNum((unsigned long)analogRead(PINS[i]));
  bodySend();
  seq++;
}

// A beacon carries only micros(), read as it goes out on an idle line (the transmit buffer
// empty): between samples, a frame that waited behind nothing, for the host's clock fit.
static void maybeBeacon(unsigned long now) {
  if (beaconGapUs == 0 || now - lastBeaconUs < beaconGapUs) return;
  if ((long)(nextDueUs - now) <= (long)BEACON_WIRE_US) return;
  if (Serial.availableForWrite() < SERIAL_TX_BUFFER_SIZE - 1) return;
  unsigned long t = micros();
  bodyStart('T');
  bodyStamp(t);
  bodySend();
  lastBeaconUs = t;
}

void setup() {
  Serial.begin(BAUD);
  sendBanner();
  nextDueUs = micros();
}

void loop() {
  pollCommands();
  if (!streaming) return;
  unsigned long now = micros();
  if ((long)(now - nextDueUs) < 0) return maybeBeacon(now);
  sample();
  nextDueUs += periodUs;
  // More than a period behind (serial back-pressure): skip the missed deadlines and count them
  // in seq, so the host sees the missing samples as dropped instead of a silent burst.
  long late = (long)(micros() - nextDueUs);
  if (late > (long)periodUs) {
    unsigned long missed = (unsigned long)late / periodUs;
    seq += missed;
    nextDueUs += missed * periodUs;
  }
}
