//! A control table as register-based servos' manuals give it (Dynamixel,
//! Feetech): each item's address, size, access, area, initial value and
//! range, held as the device's bytes. Writes are checked whole before any
//! byte changes, as the devices do: a write that fails changes nothing.

/// Where an item lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Area {
    /// Non-volatile settings (the devices lock them while torque is on, or
    /// behind a lock item).
    Eeprom,
    /// Volatile control and status.
    Ram,
}

/// Who may change an item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read only: the device's own status.
    R,
    /// Read and write.
    Rw,
}

/// One end of an item's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// A fixed value.
    Is(i32),
    /// Another item's value (e.g. Goal Position within the position
    /// limits).
    Item(u16),
    /// Minus another item's value.
    Minus(u16),
}

/// How an item's bytes carry a signed value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// Unsigned.
    None,
    /// Two's complement (Dynamixel).
    Twos,
    /// Sign and magnitude, the sign in this bit (Feetech: bit 15 for
    /// positions and speeds, bit 10 for load, bit 11 for offsets).
    Bit(u8),
}

/// One item of a control table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Item {
    /// Its address.
    pub addr: u16,
    /// Its size in bytes (1, 2 or 4).
    pub size: u8,
    /// Its name, as the manual spells it.
    pub name: &'static str,
    /// EEPROM or RAM.
    pub area: Area,
    /// R or RW.
    pub access: Access,
    /// Its initial value.
    pub init: i32,
    /// The lowest value a write may give it.
    pub min: Bound,
    /// The highest.
    pub max: Bound,
    /// How its bytes carry a sign.
    pub sign: Sign,
}

impl Item {
    /// A read-only item.
    pub const fn r(addr: u16, size: u8, name: &'static str, area: Area, init: i32) -> Self {
        Item {
            addr,
            size,
            name,
            area,
            access: Access::R,
            init,
            min: Bound::Is(i32::MIN),
            max: Bound::Is(i32::MAX),
            sign: Sign::None,
        }
    }

    /// A read-write item with a fixed range.
    pub const fn rw(
        addr: u16,
        size: u8,
        name: &'static str,
        area: Area,
        init: i32,
        min: i32,
        max: i32,
    ) -> Self {
        Item {
            addr,
            size,
            name,
            area,
            access: Access::Rw,
            init,
            min: Bound::Is(min),
            max: Bound::Is(max),
            sign: Sign::None,
        }
    }

    /// The same with its range bounded by other items.
    pub const fn within(self, min: Bound, max: Bound) -> Self {
        Item { min, max, ..self }
    }

    /// The same, signed.
    pub const fn signed(self, sign: Sign) -> Self {
        Item { sign, ..self }
    }

    /// Its name as a simulator's record spells it: `Goal Position` is
    /// `goal_position`, `Secondary(Shadow) ID` `secondary_shadow_id`.
    pub fn record_name(&self) -> String {
        let mut out = String::new();
        for w in self.name.split([' ', '(', ')']).filter(|w| !w.is_empty()) {
            if !out.is_empty() {
                out.push('_');
            }
            out.push_str(&w.to_ascii_lowercase());
        }
        out
    }
}

/// Byte order of multi-byte items.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Low byte first (Dynamixel, Feetech STS).
    Little,
    /// High byte first (Feetech SCS).
    Big,
}

/// Why a write was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// The item is read only, or in EEPROM while EEPROM is locked.
    Access(&'static Item),
    /// The value is outside the item's fixed range.
    Range(&'static Item, i32),
    /// The value is outside the range another item sets.
    Limit(&'static Item, i32),
    /// The bytes do not cover whole items: they start or end inside one,
    /// or cover an address with no item.
    Length,
}

/// A device's control table: its items and their bytes.
#[derive(Debug, Clone)]
pub struct Table {
    items: &'static [Item],
    order: Order,
    mem: Vec<u8>,
}

impl Table {
    /// Every item at its initial value.
    pub fn new(items: &'static [Item], order: Order) -> Self {
        let size = items
            .iter()
            .map(|i| usize::from(i.addr) + usize::from(i.size))
            .max()
            .unwrap_or(0);
        let mut t = Table {
            items,
            order,
            mem: vec![0; size],
        };
        for i in items {
            t.put(i, i.init);
        }
        t
    }

    /// The items.
    pub fn items(&self) -> &'static [Item] {
        self.items
    }

    /// The item that starts at `addr`.
    pub fn item(&self, addr: u16) -> Option<&'static Item> {
        self.items.iter().find(|i| i.addr == addr)
    }

    /// The value of the item at `addr` (0 if there is none).
    pub fn get(&self, addr: u16) -> i32 {
        self.item(addr).map_or(0, |i| self.value(i, self.bytes(i)))
    }

    /// Sets the item at `addr` as the device itself does (no checks).
    pub fn set(&mut self, addr: u16, v: i32) {
        if let Some(i) = self.item(addr) {
            self.put(i, v);
        }
    }

    /// `len` bytes from `addr`, as a read returns them (addresses with no
    /// item read 0); `None` past the end of the table.
    pub fn read(&self, addr: u16, len: u16) -> Option<&[u8]> {
        let a = usize::from(addr);
        self.mem.get(a..a + usize::from(len))
    }

    /// Writes `data` from `addr` if every byte falls on whole writable
    /// items with values in range; `eeprom_locked` refuses EEPROM items.
    /// Returns the items written, in address order.
    ///
    /// # Errors
    /// The first reason it is refused; nothing is written then.
    pub fn write(
        &mut self,
        addr: u16,
        data: &[u8],
        eeprom_locked: bool,
    ) -> Result<Vec<&'static Item>, Refused> {
        let mut values = Vec::new();
        let mut at = 0usize;
        while at < data.len() {
            let a = u16::try_from(usize::from(addr) + at).map_err(|_| Refused::Length)?;
            let item = self.item(a).ok_or(Refused::Length)?;
            let n = usize::from(item.size);
            let bytes = data.get(at..at + n).ok_or(Refused::Length)?;
            if item.access == Access::R || (eeprom_locked && item.area == Area::Eeprom) {
                return Err(Refused::Access(item));
            }
            values.push((item, self.value(item, bytes)));
            at += n;
        }
        for &(item, v) in &values {
            let bound = |b: Bound| match b {
                Bound::Is(x) => (x, false),
                Bound::Item(a) => (self.get(a), true),
                Bound::Minus(a) => (-self.get(a), true),
            };
            let ((lo, lo_item), (hi, hi_item)) = (bound(item.min), bound(item.max));
            if v < lo || v > hi {
                let by_item = if v < lo { lo_item } else { hi_item };
                return Err(if by_item {
                    Refused::Limit(item, v)
                } else {
                    Refused::Range(item, v)
                });
            }
        }
        for &(item, v) in &values {
            self.put(item, v);
        }
        Ok(values.into_iter().map(|(i, _)| i).collect())
    }

    /// Back to every initial value.
    pub fn reset(&mut self) {
        for i in self.items {
            self.put(i, i.init);
        }
    }

    fn bytes(&self, i: &Item) -> &[u8] {
        let a = usize::from(i.addr);
        self.mem.get(a..a + usize::from(i.size)).unwrap_or(&[])
    }

    fn value(&self, i: &Item, bytes: &[u8]) -> i32 {
        let mut raw = 0u32;
        let mut push = |b: u8| raw = (raw << 8) | u32::from(b);
        match self.order {
            Order::Little => bytes.iter().rev().for_each(|&b| push(b)),
            Order::Big => bytes.iter().for_each(|&b| push(b)),
        }
        let bits = 8 * u32::from(i.size);
        match i.sign {
            Sign::None => raw as i32,
            Sign::Twos if bits < 32 => ((raw << (32 - bits)) as i32) >> (32 - bits),
            Sign::Twos => raw as i32,
            Sign::Bit(b) => {
                let m = 1u32 << b;
                let mag = (raw & !m) as i32;
                if raw & m != 0 { -mag } else { mag }
            }
        }
    }

    fn put(&mut self, i: &Item, v: i32) {
        let raw = match i.sign {
            Sign::Bit(b) if v < 0 => v.unsigned_abs() | (1 << b),
            _ => v as u32,
        };
        let n = usize::from(i.size);
        let le = raw.to_le_bytes();
        let a = usize::from(i.addr);
        if let Some(dst) = self.mem.get_mut(a..a + n) {
            for (k, d) in dst.iter_mut().enumerate() {
                let src = match self.order {
                    Order::Little => k,
                    Order::Big => n - 1 - k,
                };
                *d = le.get(src).copied().unwrap_or(0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ITEMS: &[Item] = &[
        Item::r(0, 2, "Model Number", Area::Eeprom, 1060),
        Item::rw(7, 1, "ID", Area::Eeprom, 1, 0, 252),
        Item::rw(48, 4, "Max Position Limit", Area::Eeprom, 4095, 0, 4095),
        Item::rw(52, 4, "Min Position Limit", Area::Eeprom, 0, 0, 4095),
        Item::rw(116, 4, "Goal Position", Area::Ram, 0, 0, 0)
            .within(Bound::Item(52), Bound::Item(48)),
        Item::rw(120, 2, "Offset", Area::Ram, 0, -2047, 2047).signed(Sign::Bit(11)),
        Item::rw(122, 4, "Velocity", Area::Ram, 0, -1023, 1023).signed(Sign::Twos),
    ];

    #[test]
    fn record_names_are_snake_case() {
        assert_eq!(ITEMS[4].record_name(), "goal_position");
        let shadow = Item::rw(12, 1, "Secondary(Shadow) ID", Area::Eeprom, 255, 0, 255);
        assert_eq!(shadow.record_name(), "secondary_shadow_id");
    }

    #[test]
    fn items_read_as_their_bytes_in_either_order() {
        let t = Table::new(ITEMS, Order::Little);
        assert_eq!(t.read(0, 2), Some(&[0x24, 0x04][..]));
        assert_eq!(t.read(48, 4), Some(&[0xFF, 0x0F, 0, 0][..]));
        // An address with no item reads 0; past the end, nothing.
        assert_eq!(t.read(2, 3), Some(&[0, 0, 0][..]));
        assert_eq!(t.read(124, 3), None);
        let t = Table::new(ITEMS, Order::Big);
        assert_eq!(t.read(0, 2), Some(&[0x04, 0x24][..]));
    }

    #[test]
    fn writes_are_whole_items_in_range_or_nothing() {
        let mut t = Table::new(ITEMS, Order::Little);
        // Goal Position and the offset after it, in one write.
        let mut d = 3000u32.to_le_bytes().to_vec();
        d.extend_from_slice(&[0x05, 0x08]); // -5, sign in bit 11
        assert_eq!(t.write(116, &d, false).map(|v| v.len()), Ok(2));
        assert_eq!((t.get(116), t.get(120)), (3000, -5));
        // Two's complement.
        t.write(122, &(-7i32).to_le_bytes(), false).unwrap();
        assert_eq!(t.get(122), -7);
        // Past the limit another item sets: Limit, and nothing changes.
        t.write(48, &2000u32.to_le_bytes(), false).unwrap();
        let g = 2500u32.to_le_bytes();
        assert_eq!(
            t.write(116, &g, false),
            Err(Refused::Limit(&ITEMS[4], 2500))
        );
        assert_eq!(t.get(116), 3000);
        // Outside a fixed range: Range.
        assert_eq!(
            t.write(7, &[253], false),
            Err(Refused::Range(&ITEMS[1], 253))
        );
        // Read only, or EEPROM while locked: Access.
        assert_eq!(t.write(0, &[1, 2], false), Err(Refused::Access(&ITEMS[0])));
        assert_eq!(t.write(7, &[3], true), Err(Refused::Access(&ITEMS[1])));
        // Part of an item, or an address with none: Length.
        assert_eq!(t.write(116, &[1, 2], false), Err(Refused::Length));
        assert_eq!(t.write(8, &[1], false), Err(Refused::Length));
        // A bad second item refuses the first too.
        let mut d = 100u32.to_le_bytes().to_vec();
        d.extend_from_slice(&[0, 0]);
        d.extend_from_slice(&5000i32.to_le_bytes()); // velocity beyond 1023
        assert_eq!(
            t.write(116, &d, false),
            Err(Refused::Range(&ITEMS[6], 5000))
        );
        assert_eq!(t.get(116), 3000);
        t.reset();
        assert_eq!((t.get(116), t.get(48)), (0, 4095));
    }
}
