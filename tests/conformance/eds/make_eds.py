#!/usr/bin/python3
"""Writes the EDS files of this folder (CiA 306 form, $NODEID+x default COB-IDs as vendors ship
them): cia402_drive.eds, cia402_drive_minimal.eds, imu.eds. Run it after changing the objects:
  /usr/bin/python3 tests/conformance/eds/make_eds.py
"""
import os

def hexs(v): return ("0x%X" % v if v >= 0 else str(v)) if isinstance(v,int) else v
T={'BOOL':0x1,'I8':0x2,'I16':0x3,'I32':0x4,'U8':0x5,'U16':0x6,'U32':0x7,'VS':0x9}
def var(idx, name, t, acc, val, pdo=0, sub=None):
    key = "%04X" % idx if sub is None else "%04Xsub%X" % (idx, sub)
    out = ["[%s]" % key, "ParameterName=%s" % name, "ObjectType=0x7", "DataType=0x%04X" % T[t],
           "AccessType=%s" % acc]
    if val is not None: out.append("DefaultValue=%s" % hexs(val))
    out.append("PDOMapping=%d" % pdo)
    return "\n".join(out) + "\n"
def rec(idx, name, subs, otype=0x9):
    s = "[%04X]\nParameterName=%s\nObjectType=0x%X\nSubNumber=%d\n" % (idx, name, otype, len(subs))
    for i,(sub, sname, t, acc, val, pdo) in enumerate(subs):
        s += "\n" + var(idx, sname, t, acc, val, pdo, sub)
    return s
def pdo_comm(idx, name, cob, tpdo, with5=True):
    subs=[(0,"Highest sub-index supported","U8","const",5 if with5 else 2,0),(1,"COB-ID","U32","rw",cob,0),(2,"Transmission type","U8","rw",1,0)]
    if tpdo: subs.append((3,"Inhibit time","U16","rw",0,0))
    if with5: subs.append((5,"Event timer","U16","rw",0,0))
    return rec(idx,name,subs)
def pdo_map(idx,name,entries,maxn=8):
    subs=[(0,"Number of mapped objects","U8","rw",len(entries),0)]
    for i in range(maxn):
        subs.append((i+1,"Mapped object %d"%(i+1),"U32","rw",entries[i] if i<len(entries) else 0,0))
    return rec(idx,name,subs)
def drive(name, vendor, product, minimal):
    o=[]
    o.append(var(0x1000,"Device type","U32","ro",0x00020192))
    o.append(var(0x1001,"Error register","U8","ro",0,1))
    o.append(var(0x1008,"Manufacturer device name","VS","const",name))
    o.append(rec(0x1016,"Consumer heartbeat time",[(0,"Number of entries","U8","const",1,0),(1,"Consumer heartbeat time 1","U32","rw",0,0)],0x8))
    o.append(var(0x1017,"Producer heartbeat time","U16","rw",0))
    o.append(rec(0x1018,"Identity object",[(0,"Number of entries","U8","const",4,0),(1,"Vendor-ID","U32","ro",vendor,0),(2,"Product code","U32","ro",product,0),(3,"Revision number","U32","ro",0x00020001,0),(4,"Serial number","U32","ro",0,0)]))
    for k in range(4):
        o.append(pdo_comm(0x1400+k,"RPDO%d communication parameter"%(k+1),"$NODEID+0x%X"%(0x200+0x100*k) if k==0 else "$NODEID+0x8000%04X"%(0x200+0x100*k), False, with5=not minimal))
    for k in range(4):
        o.append(pdo_map(0x1600+k,"RPDO%d mapping parameter"%(k+1),[0x60400010,0x60710010] if k==0 else [], 4 if minimal else 8))
    for k in range(4):
        o.append(pdo_comm(0x1800+k,"TPDO%d communication parameter"%(k+1),"$NODEID+0x%X"%(0x180+0x100*k) if k<2 else "$NODEID+0x8000%04X"%(0x180+0x100*k), True))
    for k in range(4):
        o.append(pdo_map(0x1A00+k,"TPDO%d mapping parameter"%(k+1),[0x60410010,0x60640020] if k==0 else ([0x606C0020] if k==1 else []), 4 if minimal else 8))
    o.append(var(0x603F,"Error code","U16","ro",0,1))
    o.append(var(0x6040,"Controlword","U16","rw",0,1))
    o.append(var(0x6041,"Statusword","U16","ro",0x0250,1))
    o.append(var(0x605A,"Quick stop option code","I16","rw",2))
    o.append(var(0x6060,"Modes of operation","I8","rw",0,1))
    o.append(var(0x6061,"Modes of operation display","I8","ro",0,1))
    o.append(var(0x6064,"Position actual value","I32","ro",0,1))
    o.append(var(0x606C,"Velocity actual value","I32","ro",0,1))
    o.append(var(0x6071,"Target torque","I16","rw",0,1))
    o.append(var(0x6072,"Max torque","U16","rw",3000,1))
    o.append(var(0x6076,"Motor rated torque","U32","ro",1000))
    o.append(var(0x6077,"Torque actual value","I16","ro",0,1))
    o.append(var(0x6007,"Abort connection option code","I16","rw",1))
    if not minimal:
        o.append(var(0x6065,"Following error window","U32","rw",10000))
        o.append(var(0x6085,"Quick stop deceleration","U32","rw",0xFFFFFFFF))
        o.append(var(0x6087,"Torque slope","U32","rw",0))
        o.append(rec(0x60C2,"Interpolation time period",[(0,"Highest sub-index supported","U8","const",2,0),(1,"Interpolation time period value","U8","rw",1,0),(2,"Interpolation time index","I8","rw",-3,0)]))
        o.append(var(0x6502,"Supported drive modes","U32","ro",0x000003ED))
    return o
def header(name, desc, mand, opt, man):
    return ("[FileInfo]\nFileName=%s.eds\nFileVersion=1\nFileRevision=0\nEDSVersion=4.0\nDescription=%s\nCreatedBy=ilcan tests (issue 16)\n\n"
            "[DeviceInfo]\nVendorName=ilcan test vendor\nProductName=%s\nBaudRate_1000=1\nSimpleBootUpMaster=0\nSimpleBootUpSlave=1\nGranularity=8\nNrOfRXPDO=4\nNrOfTXPDO=4\nLSS_Supported=0\n\n"
            "[DummyUsage]\nDummy0002=1\nDummy0003=1\nDummy0004=1\nDummy0005=1\nDummy0006=1\nDummy0007=1\n\n") % (name, desc, name)
def write(path, name, desc, objs):
    idxs=[]
    for o in objs:
        k=o.split("]")[0][1:]
        idxs.append(int(k,16))
    mand=[i for i in idxs if i in (0x1000,0x1001,0x1018)]
    opt=[i for i in idxs if i not in mand and i<0x2000 or i>=0x6000]
    man=[i for i in idxs if 0x2000<=i<0x6000]
    s=header(name,desc,mand,opt,man)
    def lst(title, l):
        r="[%s]\nSupportedObjects=%d\n"%(title,len(l))
        for n,i in enumerate(l): r+="%d=0x%04X\n"%(n+1,i)
        return r+"\n"
    s+=lst("MandatoryObjects",mand)+lst("OptionalObjects",[i for i in opt if i not in mand])+lst("ManufacturerObjects",man)
    s+="\n".join(objs)
    open(path,"w").write(s)
d=os.path.dirname(os.path.abspath(__file__)) + "/"
write(d+"cia402_drive.eds","cia402_drive","CiA 402 servo drive, cyclic synchronous torque: the objects ilcan-rt configures, PDO mappings as shipped",drive("CST servo drive",0x0000ABCD,0x00402001,False))
write(d+"cia402_drive_minimal.eds","cia402_drive_minimal","CiA 402 drive with the mandatory objects only: no 0x6065, 0x6085, 0x6087, 0x60C2, 0x6502, no RPDO deadline (0x14xx:05), at most 4 mapped objects per PDO",drive("minimal CST drive",0x0000ABCD,0x00402002,True))
imu=[]
imu.append(var(0x1000,"Device type","U32","ro",0x00000000))
imu.append(var(0x1001,"Error register","U8","ro",0,1))
imu.append(var(0x1008,"Manufacturer device name","VS","const","IMU"))
imu.append(rec(0x1016,"Consumer heartbeat time",[(0,"Number of entries","U8","const",1,0),(1,"Consumer heartbeat time 1","U32","rw",0,0)],0x8))
imu.append(var(0x1017,"Producer heartbeat time","U16","rw",0))
imu.append(rec(0x1018,"Identity object",[(0,"Number of entries","U8","const",4,0),(1,"Vendor-ID","U32","ro",0x0000ABCD,0),(2,"Product code","U32","ro",0x00001640,0),(3,"Revision number","U32","ro",1,0),(4,"Serial number","U32","ro",0,0)]))
for k in range(4):
    imu.append(pdo_comm(0x1800+k,"TPDO%d communication parameter"%(k+1),"$NODEID+0x%X"%(0x180+0x100*k) if k<2 else "$NODEID+0x8000%04X"%(0x180+0x100*k), True))
for k in range(4):
    imu.append(pdo_map(0x1A00+k,"TPDO%d mapping parameter"%(k+1),[0x21000110,0x21000210,0x21000310,0x21020010] if k==0 else ([0x21010110,0x21010210,0x21010310,0x21020010] if k==1 else [])))
imu.append(rec(0x2100,"Acceleration",[(0,"Number of entries","U8","const",3,0),(1,"X","I16","ro",0,1),(2,"Y","I16","ro",0,1),(3,"Z","I16","ro",300,1)],0x8))
imu.append(rec(0x2101,"Angular rate",[(0,"Number of entries","U8","const",3,0),(1,"X","I16","ro",0,1),(2,"Y","I16","ro",0,1),(3,"Z","I16","ro",0,1)],0x8))
imu.append(var(0x2102,"Sample counter","U16","ro",0,1))
write(d+"imu.eds","imu","end-effector IMU node: accelerometer and gyroscope TPDOs with a sample counter",imu)
